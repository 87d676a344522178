# SpectraQuest Gearbox Fault Diagnostics Simulator, as recorded by Pandya & Parey
# ("Gearbox Fault Diagnosis Data", OpenEI submission 623, CC BY 4.0): four accelerometers,
# two-stage gearbox, healthy / broken tooth, load 0-90 %. What the source does not say is
# written here as unknown, never guessed:
# - tooth counts: only the input pinion's 32 teeth are inferred (the dominant line family at
#   0.07439 cycles/sample with exact harmonics, read as the input stage's mesh); the rest are null;
# - units: none given ("unknown": the analysis is unit-free, in the order domain);
# - sample rate: quoted by third parties as 5 kHz without a source (recording.sample_rate);
#   the analysis does not depend on it (the shaft angle comes from the mesh phase per sample).
name: spectraquest-gearbox
description: SpectraQuest GDS two-stage gearbox (Pandya & Parey, OpenEI 623), no tachometer
gearbox:
  reference_shaft: input
  shafts: [input, intermediate, output]
  stages:
    - {name: s1, driver: input, driven: intermediate, driver_teeth: 32, driven_teeth: null}
    - {name: s2, driver: intermediate, driven: output, driver_teeth: null, driven_teeth: null}
speed:
  source: vibration       # no tachometer channel: track the input stage's mesh line
  shaft: input
  track_stage: s1
  nominal_hz: 30          # "30hz" in the file names (informational)
  channel: a1             # one angle track for every channel (the first channel; the four show the
                          # mesh family about equally: 2.8-8.2 decades summed over 5 harmonics)
vibration_channels:
  - {name: a1, column: a1, position: "accelerometer 1 (direction 1 of 4)", unit: unknown}
  - {name: a2, column: a2, position: "accelerometer 2 (direction 2 of 4)", unit: unknown}
  - {name: a3, column: a3, position: "accelerometer 3 (direction 3 of 4)", unit: unknown}
  - {name: a4, column: a4, position: "accelerometer 4 (direction 4 of 4)", unit: unknown}
recording:
  sample_rate: 5000
  sample_rate_source: "quoted by third parties as 5 kHz without a source; unconfirmed"
  load_unit: "%"
  frame_samples: 1000
