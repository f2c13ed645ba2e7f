"""A study's results folder read back: its study, its table, decided again (``finger-opt report``).

The table comes from the folder, or from the study's storage (with ``storage``, or when the folder
has none yet), e.g. after other machines finished their share; then :func:`.finish.finish_study`
writes what the report reads.
"""

from __future__ import annotations

from pathlib import Path

from .finish import Finished, finish_study, parameter_space


def finish_folder(folder: Path, storage: str | None = None, views: bool = True, progress=None) -> Finished:
    """Decide again from a stored study (``finger-opt report``): its table, or the storage's.

    With ``storage`` (or without a stored table) the table is read from the study's storage
    first, e.g. after other machines finished their share.
    """
    import yaml

    from .results import read_meta, read_table
    from .runner import local_url
    from .spec import parse_study

    folder = Path(folder)
    meta = read_meta(folder)
    cfg = yaml.safe_load((folder / "study.yaml").read_text())
    st = parse_study(cfg["study"], meta.get("source", "<stored>"), problem_data=cfg["base_problem"])
    search = meta["type"] == "search"
    if storage or not (folder / "results.parquet").is_file():
        from .backend import storage_errors

        url = storage or local_url(folder)
        if search:
            from .search import open_study, search_table

            ost, _ = open_study(st, url, 60.0, False)
            with storage_errors(url):
                table = search_table(ost, st)
        else:
            from .storage import PointStore
            from .sweep import sweep_table

            store = PointStore(url, st.name, st.config_hash(), st.config())
            try:
                with storage_errors(url):
                    table = sweep_table(store, st)
            finally:
                store.close()
    else:
        table = read_table(folder)
    params, grids = parameter_space(st, search)
    return finish_study(st, folder, table, params, grids=grids, views=views, progress=progress)
