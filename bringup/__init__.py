"""The stack's composition (its "launch file"): which processes ``jde up`` starts, with what
arguments and credentials, and the ``jde`` command."""
