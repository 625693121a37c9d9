"""The live application: glove in, sliding-window trajectory optimisation, rig out.

* :mod:`~ocp_hand.live.loop`: the loop (reception, solving, setpoints) and its stats;
* :mod:`~ocp_hand.live.solver`: the sliding window's worker, on a thread or a process;
* :mod:`~ocp_hand.live.realtime`: the real-time settings (``SCHED_FIFO``, a CPU latency
  request);
* :mod:`~ocp_hand.live.demo`: glove and rig simulated in one process.

It composes :mod:`ocp_hand.glove`, :mod:`ocp_hand.ocp` and :mod:`ocp_hand.rig`; nothing
below it imports it.
"""
