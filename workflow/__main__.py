import sys

# Ctrl-C while the command line is still being imported is an interrupt
# like any other (exit status 130, one line), not a traceback
try:
    from .cli import main
except KeyboardInterrupt:
    print("interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
