"""Migrations: an empty database upgraded to head has exactly the models' schema."""

from __future__ import annotations

import json
import multiprocessing
import shutil
from pathlib import Path
from typing import Any

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import Column, Integer, LargeBinary, MetaData, bindparam, inspect, select, text
from sqlalchemy.exc import IntegrityError

from db import migrate
from db.engine import make_engine
from db.migrate import current, downgrade, head, upgrade
from db.models import Base, CacheEntry, Evaluation, Individual
from db.packing import DEFLATE_1, pack_json, pack_text
from tests.db.helpers import new_run, open_db

# A finished run 1 in the columns every revision from 0004 on has.
RUN_1 = (
    "INSERT INTO runs (id, name, config, status, generation, generations_total,"
    " evaluations_done, cache_hits, eval_seconds, created_at, updated_at) VALUES"
    " (1, 'r', '{}', 'finished', 1, 1, 1, 0, 0, '2030-01-01', '2030-01-01')"
)
# Run 1's evaluation "a", done, with its cache key and payload in the form of the revision.
EVALUATION_1A = (
    "INSERT INTO evaluations (id, run_id, generation, request_id, cache_key, payload, status,"
    " cached, attempts) VALUES ('1:a', 1, 0, 'a', :key, :payload, 'done', false, 1)"
)


def _diff(url: str, metadata: MetaData) -> list[Any]:
    engine = make_engine(url)
    try:
        with engine.connect() as connection:
            context = MigrationContext.configure(connection, opts={"compare_type": True})
            return list(compare_metadata(context, metadata))
    finally:
        engine.dispose()


def test_upgrade_gives_exactly_the_models_schema(empty_url: str) -> None:
    assert current(empty_url) is None
    upgrade(empty_url)
    assert current(empty_url) == head() == "0010"
    assert _diff(empty_url, Base.metadata) == []


def test_the_schema_comparison_sees_a_drift(empty_url: str) -> None:
    # Guards the test above against comparing nothing with nothing.
    upgrade(empty_url)
    drifted = MetaData(naming_convention=Base.metadata.naming_convention)
    for table in Base.metadata.tables.values():
        table.to_metadata(drifted)
    drifted.tables["runs"].append_column(Column("extra", Integer))
    drifted.tables["cache"].c.fitness.type = Integer()
    kinds = {
        entry[0] if isinstance(entry, tuple) else entry[0][0] for entry in _diff(empty_url, drifted)
    }
    assert kinds == {"add_column", "modify_type"}


def test_upgrade_twice_is_a_no_op(empty_url: str) -> None:
    upgrade(empty_url)
    db = open_db(empty_url)
    run_id = new_run(db)
    upgrade(empty_url)
    assert current(empty_url) == head()
    with db.read() as session:
        assert session.execute(text("SELECT id FROM runs")).scalars().all() == [run_id]
    db.engine.dispose()


def test_upgrades_keep_the_rows_of_earlier_revisions(empty_url: str) -> None:
    """0002 drops a column of runs and 0003 rebuilds evaluations on SQLite: no run, no
    generation and no evaluation may be lost on the way (a rebuild of a table others
    refer to would cascade-delete them)."""
    upgrade(empty_url, revision="0001")
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        connection.execute(
            text(
                "INSERT INTO runs (id, name, config, seed, status, generation, generations_total,"
                " evaluations_done, cache_hits, eval_seconds, created_at, updated_at) VALUES"
                " (1, 'r', '{\"seed\": 5}', 5, 'finished', 1, 1, 1, 0, 0,"
                " '2030-01-01', '2030-01-01')"
            )
        )
        connection.execute(
            text(
                "INSERT INTO generations (run_id, generation, stats, evaluations, cache_hits,"
                " seconds, created_at) VALUES (1, 0, '{}', 1, 0, 1.0,"
                " '2030-01-01')"
            )
        )
        connection.execute(
            text(
                "INSERT INTO evaluations (id, run_id, generation, request_id, cache_key,"
                " payload, status, cached, attempts)"
                " VALUES ('1:a', 1, 0, 'a', 'ab', '{}', 'queued', false, 1),"
                " ('1:b', 1, 0, 'b', 'cd', '{}', 'done', false, 1)"
            )
        )
    engine.dispose()
    upgrade(empty_url)
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        assert connection.execute(text("SELECT count(*) FROM runs")).scalar() == 1
        assert connection.execute(text("SELECT count(*) FROM generations")).scalar() == 1
        # 0008: an evaluation that waited goes (its run rebuilds it from its engine state);
        # a finished one stays.
        assert connection.execute(
            text("SELECT run_id, request_id, status FROM evaluations")
        ).all() == [(1, "b", "done")]
    engine.dispose()


def test_0005_moves_summaries_into_columns_and_keeps_whole_results(empty_url: str) -> None:
    upgrade(empty_url, revision="0004")
    engine = make_engine(empty_url)
    summary = '{"status": "unstable", "reason": "exploded", "distance": -0.25, "flipped": true}'
    whole = '{"status": "ok", "distance": 1.5, "mean_height": 0.2, "trajectory": [[0, 1]]}'
    with engine.begin() as connection:
        connection.execute(text(RUN_1))
        for id_, result in (("a", summary), ("b", "null"), ("c", None)):
            connection.execute(
                text(
                    "INSERT INTO evaluations (id, run_id, generation, request_id, cache_key,"
                    " payload, status, cached, attempts, result)"
                    " VALUES (:id, 1, 0, :request, 'ab', '{}', 'done', false, 1, :result)"
                ),
                {"id": f"1:{id_}", "request": id_, "result": result},
            )
        # Cache keys are hex digests (0007 keeps them as bytes): aa, bb and cc here.
        for key, result in (("aa", summary), ("bb", whole), ("cc", "null")):
            connection.execute(
                text(
                    "INSERT INTO cache (key, fitness, result, created_at)"
                    " VALUES (:key, 1.0, :result, '2030-01-01')"
                ),
                {"key": key, "result": result},
            )
    engine.dispose()
    upgrade(empty_url)
    db = open_db(empty_url)
    with db.read() as session:
        rows = {e.id: e.result for e in session.scalars(select(Evaluation))}
        cache = {c.key: (c.summary, c.result) for c in session.scalars(select(CacheEntry))}
    db.engine.dispose()
    moved = {"status": "unstable", "reason": "exploded", "distance": -0.25, "flipped": True}
    assert rows == {"1:a": moved, "1:b": None, "1:c": None}
    assert cache["aa"] == (moved, None)  # a summary alone: the columns hold all of it
    assert cache["bb"] == (
        {"status": "ok", "distance": 1.5, "mean_height": 0.2},
        {"status": "ok", "distance": 1.5, "mean_height": 0.2, "trajectory": [[0, 1]]},
    )
    assert cache["cc"] == (None, None)
    downgrade(empty_url, revision="0004")
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        back = dict(connection.execute(text("SELECT id, result FROM evaluations")).all())
    engine.dispose()
    restored = back["1:a"]  # JSON text on SQLite, decoded by psycopg
    assert (json.loads(restored) if isinstance(restored, str) else restored) == moved


def test_0006_packs_payloads_and_programs_and_unpacks_them_on_the_way_down(
    empty_url: str,
) -> None:
    upgrade(empty_url, revision="0005")
    payload = {"programs": ["(sin (* x 0.5))", "(cos x)", "(* x x)"], "phases": [0.5, 0.25]}
    programs = {0: "(sin (* x 0.5))\n(cos x)\n(* x x)", 1: "+:1/3,-:2/5,+:1/2,-:3/4"}
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        connection.execute(text(RUN_1))
        connection.execute(text(EVALUATION_1A), {"key": "ab", "payload": json.dumps(payload)})
        for idx, program in programs.items():
            connection.execute(
                text(
                    "INSERT INTO individuals (run_id, generation, population, idx, program)"
                    " VALUES (1, 0, :population, :idx, :program)"
                ),
                {"population": "fs"[idx], "idx": idx, "program": program},
            )
    engine.dispose()
    upgrade(empty_url)
    db = open_db(empty_url)
    with db.read() as session:
        assert session.scalars(select(Evaluation.payload)).one() == payload
        read = dict(session.execute(select(Individual.idx, Individual.program)).all())
        stored = session.execute(text("SELECT payload FROM evaluations")).scalar_one()
    db.engine.dispose()
    assert read == programs
    assert bytes(stored)[0] == DEFLATE_1 and len(stored) < len(json.dumps(payload))
    downgrade(empty_url, revision="0005")
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        back = connection.execute(text("SELECT payload FROM evaluations")).scalar_one()
        kept = dict(connection.execute(text("SELECT idx, program FROM individuals")).all())
    engine.dispose()
    assert (json.loads(back) if isinstance(back, str) else back) == payload  # psycopg decodes
    assert kept == programs


def test_0007_keeps_cache_keys_as_their_bytes_and_back(empty_url: str) -> None:
    upgrade(empty_url, revision="0006")
    key = ("0123456789abcdef" * 2)[:30]  # 15 bytes: what 0010 leaves of a key
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        connection.execute(text(RUN_1))
        connection.execute(
            text(EVALUATION_1A).bindparams(bindparam("payload", type_=LargeBinary())),
            {"key": key, "payload": pack_json({"programs": []})},
        )
        connection.execute(
            text("INSERT INTO cache (key, fitness, created_at) VALUES (:key, 1.5, '2030-01-01')"),
            {"key": key},
        )
    engine.dispose()
    upgrade(empty_url, revision="0009")  # 0010 drops the evaluations' keys
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        evaluated = connection.execute(text("SELECT cache_key FROM evaluations")).scalar_one()
        stored = connection.execute(text("SELECT key FROM cache")).scalar_one()
        by_key = connection.execute(
            text("SELECT fitness FROM cache WHERE key = :key").bindparams(
                bindparam("key", type_=LargeBinary())
            ),
            {"key": bytes.fromhex(key)},
        ).scalar_one()
    engine.dispose()
    assert bytes(evaluated) == bytes(stored) == bytes.fromhex(key) and by_key == 1.5
    downgrade(empty_url, revision="0006")
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        assert connection.execute(text("SELECT cache_key FROM evaluations")).scalar_one() == key
        assert connection.execute(text("SELECT key FROM cache")).scalar_one() == key
    engine.dispose()


def test_0009_keys_individuals_by_where_they_stand_and_back(empty_url: str) -> None:
    upgrade(empty_url, revision="0008")
    engine = make_engine(empty_url)
    insert = text(
        "INSERT INTO individuals (run_id, generation, population, idx, program)"
        " VALUES (1, :g, :p, :i, :program)"
    ).bindparams(bindparam("program", type_=LargeBinary()))
    rows = [(g, p, i) for g in (0, 1) for p in ("f", "s") for i in (0, 1)]
    with engine.begin() as connection:
        connection.execute(text(RUN_1))
        for g, p, i in rows:
            connection.execute(insert, {"g": g, "p": p, "i": i, "program": pack_text("x")})
    engine.dispose()
    upgrade(empty_url)
    engine = make_engine(empty_url)
    key = inspect(engine).get_pk_constraint("individuals")["constrained_columns"]
    assert key == ["run_id", "generation", "population", "idx"]
    assert "id" not in {c["name"] for c in inspect(engine).get_columns("individuals")}
    with engine.begin() as connection:
        kept = connection.execute(
            text("SELECT generation, population, idx FROM individuals ORDER BY 1, 2, 3")
        ).all()
        assert [tuple(r) for r in kept] == rows
        with pytest.raises(IntegrityError), connection.begin_nested():  # the key is unique
            connection.execute(insert, {"g": 0, "p": "f", "i": 0, "program": pack_text("y")})
    engine.dispose()
    downgrade(empty_url, revision="0008")
    engine = make_engine(empty_url)
    assert inspect(engine).get_pk_constraint("individuals")["constrained_columns"] == ["id"]
    with engine.begin() as connection:
        ids = connection.execute(text("SELECT id FROM individuals")).scalars().all()
    engine.dispose()
    assert len(set(ids)) == len(rows) and None not in ids


def test_0010_keys_evaluations_by_run_and_request_and_back(empty_url: str) -> None:
    upgrade(empty_url, revision="0009")
    key = "0123456789abcdef" * 2  # 16 bytes: 0010 keeps the first 15
    engine = make_engine(empty_url)
    with engine.begin() as connection:
        connection.execute(text(RUN_1))
        connection.execute(
            text(EVALUATION_1A).bindparams(
                bindparam("key", type_=LargeBinary()), bindparam("payload", type_=LargeBinary())
            ),
            {"key": bytes.fromhex(key), "payload": pack_json({"programs": ["x"]})},
        )
        connection.execute(text("UPDATE evaluations SET worker = 'host-1:42'"))
        connection.execute(
            text(
                "INSERT INTO individuals (run_id, generation, population, idx, program, depth,"
                " link) VALUES (1, 0, 'f', 7, :program, 3, 2)"
            ).bindparams(bindparam("program", type_=LargeBinary())),
            {"program": pack_text("(sin x)")},
        )
        connection.execute(
            text(
                "INSERT INTO cache (key, fitness, created_at, distance)"
                " VALUES (:key, 1.5, '2030-01-01', 0.25)"
            ).bindparams(bindparam("key", type_=LargeBinary())),
            {"key": bytes.fromhex(key)},
        )
    engine.dispose()
    upgrade(empty_url)
    engine = make_engine(empty_url)
    schema = inspect(engine)
    assert schema.get_pk_constraint("evaluations")["constrained_columns"] == [
        "run_id",
        "request_id",
    ]
    columns = [c["name"] for c in schema.get_columns("evaluations")]
    assert "id" not in columns
    assert [i["name"] for i in schema.get_indexes("evaluations")] == ["ix_evaluations_failed"]
    if engine.dialect.name == "postgresql":  # 8-byte columns first: no padding
        assert columns[:5] == ["fitness", "finished_at", "seconds", "distance", "mean_height"]
        assert [c["name"] for c in schema.get_columns("cache")][:2] == ["fitness", "distance"]
    assert "created_at" not in {c["name"] for c in schema.get_columns("cache")}
    insert = text(
        "INSERT INTO evaluations (run_id, generation, request_id, payload, status,"
        " cached, attempts) VALUES (1, 0, 'a', :payload, 'done', false, 1)"
    ).bindparams(bindparam("payload", type_=LargeBinary()))
    with engine.begin() as connection, pytest.raises(IntegrityError):  # the key is unique
        connection.execute(insert, {"payload": b"\x00"})
    engine.dispose()
    db = open_db(empty_url)
    with db.read() as session:
        (evaluation,) = session.scalars(select(Evaluation)).all()
        entry = session.scalars(select(CacheEntry)).one()
        assert (evaluation.id, evaluation.payload) == ("1:a", {"programs": ["x"]})
        assert (evaluation.worker, evaluation.worker_id) == ("host-1:42", 1)
        assert (entry.key, entry.fitness, entry.distance) == (key[:30], 1.5, 0.25)
        individual = session.scalars(select(Individual)).one()
        assert (individual.idx, individual.program, individual.depth, individual.link) == (
            7,
            "(sin x)",
            3,
            2,
        )
    db.engine.dispose()
    downgrade(empty_url, revision="0009")
    engine = make_engine(empty_url)
    schema = inspect(engine)
    assert schema.get_pk_constraint("evaluations")["constrained_columns"] == ["id"]
    assert [i["column_names"] for i in schema.get_indexes("evaluations")] == [["run_id", "status"]]
    with engine.begin() as connection:
        kept = connection.execute(
            text("SELECT id, run_id, request_id, worker FROM evaluations")
        ).all()
        assert [tuple(r) for r in kept] == [("1:a", 1, "a", "host-1:42")]
        assert connection.execute(text("SELECT fitness FROM cache")).scalar_one() == 1.5
        assert connection.execute(text("SELECT idx, depth, link FROM individuals")).one() == (
            7,
            3,
            2,
        )
    assert "workers" not in schema.get_table_names()
    engine.dispose()


def test_downgrade_to_base_and_back(empty_url: str) -> None:
    upgrade(empty_url)
    downgrade(empty_url, revision="base")
    assert current(empty_url) is None
    engine = make_engine(empty_url)
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    engine.dispose()
    upgrade(empty_url)
    assert _diff(empty_url, Base.metadata) == []


@pytest.mark.parametrize(
    "statement",
    [
        "INSERT INTO runs (name, config, status, generation, generations_total,"
        " evaluations_done, cache_hits, eval_seconds, created_at, updated_at)"
        " VALUES ('r', '{}', 'sleeping', 0, 1, 0, 0, 0, '2030-01-01', '2030-01-01')",
        "INSERT INTO individuals (run_id, generation, population, idx, program)"
        " VALUES (1, 0, 'x', 0, '(x)')",
        "INSERT INTO evaluations (run_id, generation, request_id, payload,"
        " status, cached, attempts) VALUES (1, 0, 'a', 'x', 'queued', false, 1)",
    ],
    ids=["run-status", "population", "evaluation-status"],
)
def test_vocabularies_are_checked_by_the_database(empty_url: str, statement: str) -> None:
    upgrade(empty_url)
    db = open_db(empty_url)
    new_run(db)
    with pytest.raises(IntegrityError), db.write() as session:
        session.execute(text(statement))
    db.engine.dispose()


def _upgrade_in_child(url: str) -> str | None:
    upgrade(url)
    return current(url)


def test_concurrent_upgrades_from_several_processes(empty_url: str) -> None:
    with multiprocessing.get_context("spawn").Pool(3) as pool:
        revisions = pool.map(_upgrade_in_child, [empty_url] * 3)
    assert revisions == [head()] * 3
    assert _diff(empty_url, Base.metadata) == []


def test_revision_writes_the_next_numbered_migration(
    empty_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # On a copy of the migrations, so the package's own versions stay untouched.
    copy = tmp_path / "migrations"
    shutil.copytree(migrate.MIGRATIONS_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(migrate, "MIGRATIONS_DIR", copy)
    upgrade(empty_url)
    last = migrate.head()
    assert last is not None
    following = f"{int(last) + 1:04d}"
    path = migrate.revision(empty_url, message="nothing changed")
    assert path == copy / "versions" / f"{following}_nothing_changed.py"
    source = path.read_text()
    compile(source, str(path), "exec")
    assert f"Revises: {last}" in source
    assert "op." not in source  # the models match the database: nothing to do
    assert migrate.head() == following
