"""`python -m occplan` runs the `occplan` command."""

from occplan.cli import main

if __name__ == "__main__":
    main()
