"""mimic's policies as LeRobot policies, found by the stock ``lerobot-*`` commands.

Two policy types, each a LeRobot plug-in by LeRobot's naming convention
(``configuration_<type>.py`` with a ``@PreTrainedConfig.register_subclass`` config,
``modeling_<type>.py`` with the ``PreTrainedPolicy``, ``processor_<type>.py`` with
``make_<type>_pre_post_processors``):

* ``mimic_correspondence`` — the correspondence models (``model`` = mlp, linear, kernel-*, svr-*);
  mlp and linear train in ``lerobot-train``'s own loop, all seven are exported from mimic
  checkpoints (:func:`.export.export_lerobot`);
* ``mimic_pilqr`` — the PILQR controller (trained by ``mimic train pilqr``, then exported).

The stock commands import this package with ``--policy.discover_packages_path=mimic.policies.lerobot_plugin``::

    lerobot-train --policy.discover_packages_path=mimic.policies.lerobot_plugin \\
        --policy.type=mimic_correspondence --dataset.repo_id=local/vive --dataset.root=DATASET ...

Inputs are standardised inside the model (z-scores from the dataset's stats, kept in
``model.safetensors``), so the pre/post processors only batch and move tensors, and a checkpoint is
self-contained: mimic reads it with :func:`mimic.policies.load_policy`.
"""
