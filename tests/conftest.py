"""How the suite starts its children: with SIGINT at its default disposition, whatever the test
runner inherited. A background job of a non-interactive shell (``python -m pytest -q &`` in a
script, ``nohup``, many CI runners) starts with SIGINT ignored, and an ignored signal stays
ignored in every child across exec: a test that stops a ``fleet`` command with SIGINT (Ctrl-C)
would wait for it forever. A handled signal is reset to its default in an exec'd child, so
handling SIGINT here (as an interactive Python does) gives every child the default."""

from __future__ import annotations

import signal

if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
