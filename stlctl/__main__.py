"""``python -m stlctl``: the same command line as the ``stlctl`` script."""

from stlctl.cli import app

if __name__ == "__main__":
    app(prog_name="stlctl")
