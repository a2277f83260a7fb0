"""The one round loop and what runs it: any policy in the cell with observers (``loop``),
per-round seeding (``seeding``), metrics (``metrics``), and the local and Ray runners
(``runner``, ``ray_backend``). Below both dataset generation and evaluation."""
