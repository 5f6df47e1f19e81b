"""The bottom layer: what every other layer may import, and which imports none of them (stdlib only).

* :mod:`.errors`: the one exception tree (:class:`~cadgen_base.errors.CadgenError` and its kinds);
* :mod:`.files`: reading a user's file safely (regular files only, size limits, no /proc, /sys, /dev);
* :mod:`.jsonsafe`: strict JSON out (finite numbers only);
* :mod:`.procs`: child processes that die with their parent.

Layers, bottom up: ``cadgen_base`` < ``parts_catalog`` < ``solver`` < ``cadgen``; nothing imports upward
(``tests/test_layers.py``).
"""
