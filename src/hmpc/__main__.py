"""``python -m hmpc``: the same as the ``hmpc`` command."""

from hmpc.app.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
