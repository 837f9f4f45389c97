"""The application layer: the workflows that drive several stages, and the ``gcs`` commands.

Everything below this package is a stage that knows nothing of the others above it (see
``docs/architecture.md``); here they are put together:

    plan.py      read -> revise -> plan -> write the plan folder (``gcs plan``, the demo)
    demo.py      the whole workflow on simulated vehicles (``gcs demo``)
    commands/    argparse wiring per command: revise, plan, record/pilot/fly/demo
"""
