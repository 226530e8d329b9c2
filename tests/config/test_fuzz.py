"""Input that cannot crash it: hypothesis mutates the valid case files of cases/
(values of every type and range, missing keys, extra keys, malformed TOML, missing files);
loading plus the stability advisor must end in a valid case or one CaseError, never in any
other exception. The CLI on 2 ranks with such input is covered by tests/test_cli.py."""

import math
import pathlib
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fesed.advisor import check
from fesed.config import CaseError, load_case

from tests.conftest import CASES, particle_file_case

FILES = sorted(CASES.glob("*.toml"))
ORIGINALS = {p.name: tomllib.loads(p.read_text()) for p in FILES}


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {toml_value(x)}' for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps(doc):
    """A TOML writer for test documents: scalars first, then one [table] per top-level dict."""
    lines = [f'"{k}" = {toml_value(v)}' for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f'["{k}"]')
            lines += [f'"{kk}" = {toml_value(vv)}' for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def paths(doc, prefix=()):
    for k, v in doc.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from paths(v, prefix + (k,))


scalars = st.one_of(st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=12), st.sampled_from([0, -1, 1e-30, 1e30, 0.5, 1.0, "none", "sph-dem", "air"]))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=6)


def _at(doc, path):
    """The value at ``path`` (a tuple of keys) in a nested dict."""
    for k in path:
        doc = doc[k]
    return doc


def mutate(doc, data):
    doc = tomllib.loads(dumps(doc))                             # a deep copy
    for _ in range(data.draw(st.integers(1, 3))):
        keys = list(paths(doc))
        kind = data.draw(st.sampled_from(["set", "delete", "extra", "scale"]))
        path = data.draw(st.sampled_from(keys))
        parent = _at(doc, path[:-1])
        if kind == "delete":
            parent.pop(path[-1], None)
        elif kind == "extra":
            parent[data.draw(st.text(min_size=1, max_size=8))] = data.draw(values)
        elif kind == "scale" and isinstance(parent.get(path[-1]), (int, float)) and not isinstance(parent[path[-1]], bool):
            parent[path[-1]] = parent[path[-1]] * data.draw(st.sampled_from([-1, 0, 1e-9, 1e-3, 10, 1e6]))
        else:
            parent[path[-1]] = data.draw(values)
    return doc


def load_and_check(path):
    try:
        case = load_case(path)
    except CaseError as err:
        assert str(err).strip() and "Traceback" not in str(err)
        return "refused"
    try:
        check(case)
    except CaseError as err:
        assert "stability advisor" in str(err)
        return "advisor"
    return "accepted"


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@given(data=st.data())
def test_mutated_case_files_load_or_fail_with_one_clear_error(data, tmp_path):
    name = data.draw(st.sampled_from(sorted(ORIGINALS)))
    path = tmp_path / name
    path.write_text(dumps(mutate(ORIGINALS[name], data)))
    load_and_check(path)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_malformed_toml_is_one_clear_error(data, tmp_path):
    p = data.draw(st.sampled_from(FILES))
    text = p.read_text()
    cut = data.draw(st.integers(0, len(text)))
    junk = data.draw(st.text(max_size=5))
    path = tmp_path / p.name
    path.write_text(text[:cut] + junk + text[cut + data.draw(st.integers(0, 20)):])
    load_and_check(path)


#: the floats at the ends of the double range, where a product or a quotient underflows or overflows
EXTREMES = (5e-324, 1e-300, 1e300, 1.7e308)


def test_every_number_of_every_case_at_the_ends_of_the_float_range_is_one_clear_error(tmp_path):
    """Each numeric key of each case file set, alone, to a float near either end of the double
    range: the case loads and is checked, or fails with one CaseError (the random mutations above
    once found a diameter of 3.5e-105 m, whose mass underflowed to 0 in the advisor)."""
    for name, doc in sorted(ORIGINALS.items()):
        for path in paths(doc):
            value = _at(doc, path)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            for extreme in EXTREMES:
                changed = tomllib.loads(dumps(doc))
                _at(changed, path[:-1])[path[-1]] = extreme
                (tmp_path / name).write_text(dumps(changed))
                load_and_check(tmp_path / name)


def test_the_unmutated_cases_are_accepted_and_missing_files_refused(tmp_path, stand_in_bed):
    for p in FILES:
        if particle_file_case(p):                 # it starts from another run's bed: give it one
            doc = ORIGINALS[p.name]
            doc["particles"]["arrangement"]["path"] = str(stand_in_bed)
            p = tmp_path / p.name
            p.write_text(dumps(doc))
        assert load_and_check(p) == "accepted", p
    assert load_and_check(tmp_path / "no_such_case.toml") == "refused"
    assert load_and_check(pathlib.Path(tmp_path)) == "refused"            # a folder, not a file
