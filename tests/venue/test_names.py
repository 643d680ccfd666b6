"""The venue methods' names without the venue's modules: the CLI's ``--method`` help and check
read them for every command (``pocketnav.venue`` imports its names on first use)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


def test_the_cli_reads_the_venue_method_names_without_importing_the_venue() -> None:
    code = ("import sys, contextlib, io\n"
            "from pocketnav.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out, "
            "contextlib.suppress(SystemExit):\n"
            "    main(['track', '--help'])\n"
            "assert 'fused-rts' in out.getvalue(), out.getvalue()\n"
            "venue = sorted(m for m in sys.modules if m.startswith('pocketnav.venue'))\n"
            "assert venue == ['pocketnav.venue', 'pocketnav.venue.names'], venue\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert r.returncode == 0, r.stderr


def test_the_package_names_are_there_on_first_use() -> None:
    import pocketnav.venue as v
    from pocketnav.venue import names, track

    assert sorted(v.__all__) == sorted(set(v.__all__))
    for n in v.__all__:
        assert getattr(v, n) is not None
    assert v.METHODS is track.METHODS is names.METHODS and v.CAUSAL is track.CAUSAL
    assert set(v.CAUSAL) < set(v.METHODS)
    assert v.track_walk is track.track_walk
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        v.nope  # noqa: B018
