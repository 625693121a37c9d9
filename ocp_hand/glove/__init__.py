"""The CAN-bus data glove: its protocol, pure decoding, calibration, key frames, simulator.

* :mod:`.layout`: the glove's CAN layout (the project's ``glove.dbc`` and its map, or a
  lab's own DBC through a map file);
* :mod:`.decode`: ``can.Message`` to checked samples, every discarded frame counted;
* :mod:`.keyframes`: samples to joint time series and key frames;
* :mod:`.calibration`: gain and offset per joint from known poses;
* :mod:`.simulate`: a glove simulator with fault injection.

Built on :mod:`ocp_hand.canbus` (codec, buses, logs, recorder); decoding is pure. The live
loop that joins glove, optimisation and rig is :mod:`ocp_hand.live`; this package imports
neither it nor :mod:`ocp_hand.rig` nor :mod:`ocp_hand.ocp`.
"""
