"""Peer renderers the benchmark measures mspp against, in the same run and the same scene.

Each peer is a module with ``require()`` (raises a one-line :class:`~mspp.errors.MsppError` when
its package is missing) and ``run_peer(...)`` returning a
:class:`~mspp.bench.report.PeerResult`. Peers are optional: their packages come with the
``bench`` extra (``pip install 'mspp[bench]'``) and nothing else in mspp imports them.
:mod:`~mspp.bench.peers.common` holds what they share (interleaving, image comparisons).
"""

from __future__ import annotations

import importlib

PEERS = {"vtk": "mspp.bench.peers.vtk", "vispy": "mspp.bench.peers.vispy"}
"""Peer name -> module."""


def load_peer(name: str):
    """The peer module for ``name``, after checking that its package is installed."""
    module = importlib.import_module(PEERS[name])
    module.require()
    return module


__all__ = ["PEERS", "load_peer"]
