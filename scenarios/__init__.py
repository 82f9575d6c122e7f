"""Scenario YAML files, installed as ``fgm_drake.scenarios`` (``paper.yaml``)."""
