"""Running a controller: the one stepper, its drivers and plants, switching, safety.

``controller_like`` (what a driver drives: the stack's controller), ``stepper`` (the loop, ``Tracking``, ``follow``),
``plant`` (the interface), ``kinematic`` and ``physics`` (the plants), ``switching``
(named controllers), ``safety`` (the filter after the resolver), ``start`` (the start
pose).
"""
