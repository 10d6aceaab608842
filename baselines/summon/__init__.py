"""SUMMON (Ye et al. 2022) on the humanoid's own geometry: contact clusters -> object placement.

Pipeline, one module per step:
``body_geometry`` (posed surface points) -> ``sdf`` (merged-body signed distance grid) ->
``contacts`` (contact points, voxel downsampling, DBSCAN) -> ``placement`` (grid search +
Adam per cluster and candidate) -> ``noncollision`` (Zhang et al. 2020 score) -> ``run``.
"""
