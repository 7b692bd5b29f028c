"""The params-file reader (cpgwalk_common.params_file): whatever bytes a file holds, it
gives a mapping or one ParamFileError naming the file, never another exception."""

import os

from hypothesis import given, settings, strategies as st
import pytest

from cpgwalk_common.params_file import load_params_file, ParamFileError

EXAMPLES = int(os.environ.get('CPGWALK_FUZZ_EXAMPLES', '300'))


def write(tmp_path, data: bytes, name='p.yaml'):
    path = tmp_path / name
    path.write_bytes(data)
    return str(path)


def test_random_bytes_are_refused_in_one_line(tmp_path):
    path = write(tmp_path, bytes(range(256)) * 4)
    with pytest.raises(ParamFileError) as e:
        load_params_file(path)
    assert path in str(e.value) and 'not a text file' in str(e.value)
    assert '\n' not in str(e.value)


def test_a_directory_is_named_as_such(tmp_path):
    with pytest.raises(ParamFileError, match='is a directory'):
        load_params_file(str(tmp_path))


@pytest.mark.parametrize('text', [b'', b'# only a comment\n', b'\n\n'])
def test_an_empty_file_is_refused(tmp_path, text):
    with pytest.raises(ParamFileError, match='holds no parameters'):
        load_params_file(write(tmp_path, text))


def test_a_valid_file_is_read(tmp_path):
    path = write(tmp_path, b'cpg_left:\n  ros__parameters:\n    u0: 1.5\n')
    assert load_params_file(path) == {'cpg_left': {'ros__parameters': {'u0': 1.5}}}


VALID = b'walker_sim:\n  ros__parameters:\n    hip_stiffness: 10.0\n    slope: 0.0\n'


def mutate(data: bytes, edits):
    b = bytearray(data)
    for pos, value in edits:
        if b:
            b[pos % len(b)] = value
    return bytes(b)


@settings(max_examples=EXAMPLES, deadline=None)
@given(st.one_of(st.binary(max_size=512),
                 st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)),
                          max_size=8).map(lambda e: mutate(VALID, e))))
def test_any_bytes_give_a_mapping_or_a_clean_error(tmp_path_factory, data):
    path = write(tmp_path_factory.mktemp('fuzz'), data)
    try:
        out = load_params_file(path)
    except ParamFileError as e:
        assert path in str(e)
    else:
        assert isinstance(out, dict) and out
