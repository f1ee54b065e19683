"""The science: one subpackage per stage, and the shared modelling code they are built from
(``geometry``, ``tasks``, ``hands``, ``contact``, ``optim``, ``viz``). A stage imports shared
code, never another stage; a stage's ``run`` lives in its ``stage`` module."""
