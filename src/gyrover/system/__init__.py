"""The live on-board system of Sec. 7: sensor server, controller, communication server,
tripod camera and flight recorder as separate OS processes on an Eclipse Zenoh bus.

See docs/system.md (processes, topics, rates, failsafes, the hardware seam) and
docs/protocol.md (every message). Start it with ``gyrover robot``.
"""
