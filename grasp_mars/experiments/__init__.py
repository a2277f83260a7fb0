"""The experiments on top of the library: the cached pipeline stages (``stages``), the paper's
comparison (``reproduce``, ``grasp-mars-reproduce``) with the demo as its small preset
(``demo``, ``grasp-mars-demo``), the report on what they ran (``aggregate`` = the numbers,
``figures``, ``report`` = the markdown, ``commands`` = each stage's recorded config as the
command that reproduces it), and the one-seed pipeline changes of ``results/analysis.md``
(``experiments_table``, ``make experiments``).

Only ``grasp_mars.cli`` imports this package; it imports everything below it.
"""
