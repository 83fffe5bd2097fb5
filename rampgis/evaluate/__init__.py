"""Evaluation: data splits and agreement with ground truth."""

__all__: list[str] = []
