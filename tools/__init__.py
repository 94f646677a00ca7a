"""Measurement code shared by the tests, tools/docs_numbers.py and benchmarks/: how
closely other tools reproduce our runs (see agreement/)."""
