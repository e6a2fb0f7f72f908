"""SYNTHETIC rides: a reference plant simulated and written as contract bags, labelled synthetic in every
bag (the sample bags of ``moto-vib make-samples``). Above the dynamics and the recording, which it uses;
nothing below imports it."""
