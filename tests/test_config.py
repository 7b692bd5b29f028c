"""Parameter files in config/ agree with the cores' dataclasses."""

import os

import yaml

from cpgwalk_common.schema import as_dict, spec_map
from walker_sim.core.walker_params import WalkerParams

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')


def test_walker_params_file_matches_the_dataclass_defaults():
    with open(os.path.join(CONFIG, 'walker_params.yaml')) as f:
        doc = yaml.safe_load(f)
    values = doc['walker_sim']['ros__parameters']
    assert values == as_dict(WalkerParams())
    # and every value passes the dataclass's validation as it stands in the file
    WalkerParams(**values)


def test_every_parameter_has_unit_meaning_and_range():
    for spec in spec_map(WalkerParams).values():
        assert spec.unit and spec.meaning.endswith('.')
        assert spec.low is not None and spec.high is not None
        assert spec.name in spec.allowed()
