"""The paper's evaluation (Table 3, Figs. 2, 6, 8, 9) and known-answer metrics on the benchmark."""
