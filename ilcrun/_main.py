"""The ``ilcrun`` command's entry point (``python -m ilcrun`` too): hands over to :func:`ilcrun.cli.main`."""


def main(argv=None):
    from ilcrun.cli import main as cli_main

    return cli_main(argv)
