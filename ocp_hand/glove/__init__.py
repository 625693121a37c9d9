"""The CAN-bus data glove: protocol, pure decoding, calibration, sources, recorder, simulator.

* :mod:`.layout`: the glove's CAN layout (the project's ``glove.dbc`` and its map, or a
  lab's own DBC through a map file) and the CRC;
* :mod:`.decode`: ``can.Message`` to checked samples, every discarded frame counted;
* :mod:`.keyframes`: samples to joint time series and key frames;
* :mod:`.calibration`: gain and offset per joint from known poses;
* :mod:`.bus`: python-can buses and logs; a live source that reopens a failed bus;
* :mod:`.record`: a recorder that loses at most the last 100 ms when killed;
* :mod:`.simulate`: a glove simulator with fault injection;
* :mod:`.live`: the live loop (glove -> sliding-window optimisation -> rig), its solver
  (a thread or a process) :mod:`.live_solver`, its real-time settings (a ``SCHED_FIFO``
  priority, a CPU latency request) :mod:`.realtime`, and :mod:`.demo` (everything
  simulated).

Decoding is pure: only :mod:`.bus`, :mod:`.record` and the live loop touch buses and files.
"""
