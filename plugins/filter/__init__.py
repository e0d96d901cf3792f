"""Filters of intermediate artefacts (``filter/*``), e.g. key-pose hypotheses near the person track."""
