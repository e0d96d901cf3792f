"""Linker stages: ``linker/viterbi`` (walking), ``linker/golf_pair`` (golf), ``linker/greedy`` (baseline)."""
