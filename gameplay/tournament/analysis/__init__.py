"""Analyses that read tournament folders (``python -m gameplay.tournament.analysis.NAME --help``):

- :mod:`.rates`: one asking family's GP curve against another's at fixed question rates, over navigator seeds;
- :mod:`.adaptation`: self-play against cross-play of navigators fine-tuned with different guides;
- :mod:`.costsweep`: GP against questions of navigators fine-tuned at several question costs.
"""
