"""CAN plumbing that knows neither the glove nor the rig.

* :mod:`~ocp_hand.canbus.codec`: DBC messages to frames and back (cantools), the CRC,
  the precompiled frame encoder;
* :mod:`~ocp_hand.canbus.bus`: opening a python-can bus, a source that reopens one that
  fails;
* :mod:`~ocp_hand.canbus.logs`: every log format, in one table, read whole or refused;
* :mod:`~ocp_hand.canbus.record`: a recorder that keeps all but the last 20 ms of a kill.

:mod:`ocp_hand.glove` and :mod:`ocp_hand.rig` are built on it; it imports neither.
"""
