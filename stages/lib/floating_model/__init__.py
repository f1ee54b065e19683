"""The floating-contact model shared by the floating and whole-hand stages: variables and
state (``problem``), residual terms (``terms``, their names in ``names``), building a task's
model (``build``), force post-processing (``postprocess``) and the plan's validity checks
(``validity``)."""
