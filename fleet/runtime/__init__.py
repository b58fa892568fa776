"""The distributed runtime: the wire messages, the Zenoh bus, the world and controller
processes, the supervisor that starts and stops them, and the viewer process beside a run.
Built on ``fleet.sim``; imports neither ``fleet.output`` nor ``web`` (the viewer is started as
a process by module name)."""
