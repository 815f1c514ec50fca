"""Tables and figures of docs/RESULTS.md, computed from the per-episode CSVs (and the JSON reports and
train.csv files beside them) alone: nothing here starts SUMO, loads a network or imports torch.

- markdown.py     the one Markdown table writer every table uses, and the interval cell format
- tables.py       episode tables (mean +- std), in-training evaluations by step, best.pt against the last
                  evaluation, per-SVO-bin tables of per-agent CSVs
- seeds.py        over training seeds: each seed's row and a two-level bootstrap interval (sumo_svo.stats),
                  differences from a reference (episodes paired; seeds resampled apart between methods) with
                  the t interval on the seed means; the runner's tables over a folder of runs
- voi.py          the value-of-information summary, one line per `sumo-svo voi` report
- recognition.py  recognition runs (manifests and train.csv) and the error curves against agents and time
- training.py     training curves from run folders

`sumo-svo table KIND` and `sumo-svo plot KIND` (cli.py) call these; so do the scripts that used to hold them.
Imports only numpy, pandas, matplotlib (inside the plotting functions) and the package's ground floor
(config, errors, metrics, stats).
"""
