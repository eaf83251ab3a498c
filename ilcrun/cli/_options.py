"""Click helpers shared by commands."""

from __future__ import annotations

import click


def _is_value(token: str) -> bool:
    if not token.startswith("-"):
        return True
    try:
        float(token)
        return True
    except ValueError:
        return False


class MultiValue(click.Option):
    """An option that takes one or more values after one flag: ``--half-width 3 4 5 6``.

    Values run until the next option (a token starting with ``-`` that is not a
    number); the flag may also be repeated. The result is a tuple.
    """

    def __init__(self, *args, **kwargs):
        kwargs["multiple"] = True
        super().__init__(*args, **kwargs)

    def add_to_parser(self, parser, ctx):
        super().add_to_parser(parser, ctx)
        for name in self.opts:
            opt = parser._long_opt.get(name) or parser._short_opt.get(name)
            if opt is None:
                continue
            orig = opt.process

            def process(value, state, orig=orig):
                orig(value, state)
                while state.rargs and _is_value(state.rargs[0]):
                    orig(state.rargs.pop(0), state)

            opt.process = process
