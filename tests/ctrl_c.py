"""Child processes that take Ctrl-C as a terminal's foreground job does.

A shell's background job (a CI job, ``cmd &``) inherits SIGINT ignored, and
Python then raises no ``KeyboardInterrupt`` in it nor in the processes it
starts. A test of Ctrl-C begins its child's script with :data:`CTRL_C_ON`, so
that it means the same there.
"""

CTRL_C_ON = "import signal\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
"""Python lines that restore Ctrl-C's default (a ``KeyboardInterrupt``)."""

CLI_MAIN = "import sys\nfrom simpilco.cli import main\nsys.exit(main(sys.argv[1:]))\n"
"""Python lines that run ``simpilco`` with the script's arguments."""
