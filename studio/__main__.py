"""``python -m studio``: launch the Cheetah Jump Studio in the browser."""

import tyro

from studio.app import serve


def main() -> None:
    """Parse ``--host``/``--port`` and serve the studio until Ctrl-C."""
    tyro.cli(serve, prog="python -m studio")


if __name__ == "__main__":
    main()
