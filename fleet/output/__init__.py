"""What a user reads of runs: report figures and the strategy comparison table. Built on
``fleet.sim`` and ``fleet.recording``."""
