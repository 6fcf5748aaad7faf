"""The table every benchmark prints: what, measured, target."""


def print_table(title: str, rows: list[tuple[str, str, str]]) -> None:
    w_what = max(len('what'), *(len(r[0]) for r in rows))
    w_meas = max(len('measured'), *(len(r[1]) for r in rows))
    print(title)
    print(f"{'what':{w_what}}  {'measured':>{w_meas}}  target")
    for what, measured, target in rows:
        print(f'{what:{w_what}}  {measured:>{w_meas}}  {target}')
