"""The science: one subpackage per stage, and the shared modelling code they are built from
(``geometry``, ``tasks``; hands and optimisation as they land). A stage imports shared code,
never another stage."""
