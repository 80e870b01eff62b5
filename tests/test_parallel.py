import pytest

from bakgrasp.parallel import LocalExecutor, WorkUnitError, make_executor, run_map


def square(x: int) -> int:
    return x * x


def boom(x: int) -> int:
    if x == 3:
        raise RuntimeError("bad unit")
    return x


def test_pool_and_inline_give_the_same_results_in_order():
    items = list(range(9))
    assert (
        run_map(LocalExecutor(1), square, items) == run_map(LocalExecutor(2), square, items) == [i * i for i in items]
    )
    assert run_map(LocalExecutor(2, recycle=1), square, items) == [i * i for i in items]  # workers replaced


def test_failure_names_the_unit():
    with pytest.raises(WorkUnitError, match=r"#3 .*bad unit"):
        run_map(LocalExecutor(1), boom, list(range(5)))


def test_unknown_executor_is_a_clear_error(compose):
    from bakgrasp.config import ConfigError, settings

    with pytest.raises(ConfigError, match="executor.*'dask'"):
        make_executor(settings(compose("executor.name=dask")))
