"""``python -m quasivel``: the same command line as the ``quasivel`` console script."""

from quasivel.cli import main

if __name__ == "__main__":
    main(prog_name="quasivel")
