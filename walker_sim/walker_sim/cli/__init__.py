"""Orchestration and command line (`cpgwalk`): calls into the layers below, holds no model
logic. ``python -m walker_sim.cli`` runs :func:`walker_sim.cli.main.main`."""
