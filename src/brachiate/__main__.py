"""`python -m brachiate`: the `brachiate` command."""

from .cli import main

main()
