"""``python -m hmpc``: the same as the ``hmpc`` command."""

from hmpc.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
