try:
    from .cli import main
except KeyboardInterrupt:          # Ctrl-C while the interpreter imports pidtune itself
    import sys
    sys.stderr.write("pidtune: aborted\n")
    sys.exit(130)

main()
