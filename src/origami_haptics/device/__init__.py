"""The device API and what surrounds it: the device and its backends (:mod:`device`, the Sensoray 826 in
:mod:`s826`), homing and calibration files (:mod:`calibration`), the real-time loop (:mod:`loop`), run logs
(:mod:`runlog`, :mod:`runlog_process`, figures in :mod:`plots`) and finger trackers (:mod:`trackers`). Import the
modules directly.
"""

__all__: list[str] = []  # the public names live in the submodules listed above; nothing is imported here
