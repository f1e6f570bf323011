"""Synthetic serial chains as MJCF, for scaling benchmarks (12, 24, 48 joints...)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["serial_chain_xml", "write_serial_chain"]


def serial_chain_xml(n: int, reach: float = 1.2) -> str:
    """An n-joint serial arm: hinges alternating about z and y, equal links along z.

    Joint limits +-2.9 rad, velocity limits 2 rad/s, end-effector site ``tip``; the total
    length is ``reach`` [m].
    """
    if n < 1:
        raise ValueError(f"a chain needs at least one joint, got {n}")
    link = reach / n
    parts = [
        f'<mujoco model="chain{n}">',
        '  <compiler angle="radian" autolimits="true"/>',
        '  <default><joint range="-2.9 2.9"/>'
        '<geom type="capsule" size="0.02" contype="0" conaffinity="0"/></default>',
        "  <custom>",
        *[f'    <numeric name="qpik:velocity_limit:j{i}" data="2.0"/>' for i in range(n)],
        "  </custom>",
        "  <worldbody>",
    ]
    indent = "    "
    for i in range(n):
        axis = "0 0 1" if i % 2 == 0 else "0 1 0"
        pos = "0 0 0" if i == 0 else f"0 0 {link:.6f}"
        parts.append(f'{indent}<body name="l{i}" pos="{pos}">')
        parts.append(f'{indent}  <joint name="j{i}" axis="{axis}"/>')
        parts.append(f'{indent}  <geom fromto="0 0 0 0 0 {link:.6f}"/>')
        indent += "  "
    parts.append(f'{indent}<site name="tip" pos="0 0 {link:.6f}"/>')
    for _ in range(n):
        indent = indent[:-2]
        parts.append(f"{indent}</body>")
    parts += ["  </worldbody>", "</mujoco>"]
    return "\n".join(parts) + "\n"


def write_serial_chain(n: int, folder: Path) -> Path:
    """Write ``chain{n}.xml`` into ``folder``; returns its path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"chain{n}.xml"
    path.write_text(serial_chain_xml(n))
    return path
