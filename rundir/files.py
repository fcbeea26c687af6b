"""The names and columns of the files in a run directory, spelled here only.

They are a public contract with the project's users (README, "A run
directory"): names and columns do not change. The project's readers and
writers take them from here, through :class:`rundir.RunDir` where they can.
"""

# ---- written by `generate`
SCENE_FILE = "scene.toml"
DERIVED_FILE = "derived.json"
DERIVATION_FILE = "derivation.txt"
DATA_FILE = "system.data"
SETTINGS_FILE = "settings.in"
DECK_FILE = "impact.in"
GENERATED = (SCENE_FILE, DERIVED_FILE, DERIVATION_FILE, DATA_FILE, SETTINGS_FILE, DECK_FILE)

# ---- written by the run (the deck and workflow.runner)
RUN_JSON = "run.json"
LOCK = ".lock"
LOG_FILE = "log.lammps"
FINAL_RESTART = "final.restart"
STOP_FILE = "STOP"
#: Space held back for the run's outputs, freed when the run ends.
RESERVE_FILE = ".reserve"
#: What a resume changed (the bytes it cut, the files as they were), kept
#: while its segment runs so that a failed resume leaves the directory as it
#: was (workflow.resume.ResumeUndo).
RESUME_UNDO_DIR = ".resume-undo"
#: Checkpoints (and ``.unreadable`` after it when one is set aside).
CHECKPOINT_NAME = "checkpoint.{step}.restart"
CHECKPOINT_GLOB = CHECKPOINT_NAME.format(step="*") + "*"

#: thermo.txt (``fix print``): one line per thermo step, step 0 included.
THERMO_FILE = "thermo.txt"
THERMO_COLUMNS = ("step", "time_s", "ke_J", "pe_J", "etotal_J", "bonds_left", "bonds_broken")
#: breaks.txt (bond_style harmonic/break): one line per broken bond.
BREAKS_FILE = "breaks.txt"
BREAK_COLUMNS = ("step", "time", "id1", "id2", "x", "y", "z", "length")
#: dump.atoms (``dump custom``) and dump.bonds (``dump local`` of
#: ``compute property/local batom1 batom2 btype``).
ATOM_DUMP_FILE = "dump.atoms"
ATOM_DUMP_COLUMNS = ("id", "type", "mass", "x", "y", "z", "vx", "vy", "vz")
BOND_DUMP_FILE = "dump.bonds"
BOND_DUMP_COLUMNS = ("batom1", "batom2", "btype")
#: outcome.txt: how the deck ended the run, one line of key-value pairs
#: ``end E limit L step N``, written by the deck as its last act on each
#: way out (a run that dies earlier has none).
OUTCOME_FILE = "outcome.txt"
OUTCOME_KEYS = ("end", "limit", "step")
#: ``end``: what the deck saw (``duration``: all planned steps; ``settled``:
#: auto-stop; ``stopped``: a stability check, ``limit`` says which;
#: ``interrupted``: a stop request, checkpoint written).
OUTCOME_ENDS = ("duration", "settled", "stopped", "interrupted")
OUTCOME_LIMITS = ("none", "nan", "move", "energy")
PRODUCED = (LOG_FILE, THERMO_FILE, ATOM_DUMP_FILE, BOND_DUMP_FILE, BREAKS_FILE, FINAL_RESTART,
            OUTCOME_FILE, RUN_JSON, STOP_FILE)

# ---- written by the analysis (final outputs; partial ones go to PARTIAL_DIR)
CATALOG_FILE = "fragments.csv"
#: Columns of fragments.csv, in order; then ``mass_<material>_kg`` for each
#: material and ``mass_from_<body>_kg`` for each body when they are known.
#: Integers: CATALOG_INTEGERS; every other column a float.
CATALOG_COLUMNS = (
    "fragment_id", "n_elements", "mass_kg",
    "x_m", "y_m", "z_m",
    "vx_m_s", "vy_m_s", "vz_m_s",
    "speed_m_s", "azimuth_deg", "elevation_deg",
    "first_atom_id",
    "diameter_m", "a_m", "b_m", "c_m",
    "spin_x_rad_s", "spin_y_rad_s", "spin_z_rad_s", "spin_period_s",
)
CATALOG_INTEGERS = ("fragment_id", "n_elements", "first_atom_id")
SUMMARY_FILE = "summary.json"
CHECKS_FILE = "checks.json"
#: the figures of a run (one per file) and the sheet that gathers them
ENERGY_FIGURE, SPEED_FIGURE, MASS_FIGURE = "fig_energy.png", "fig_speed.png", "fig_mass.png"
ANGLES_FIGURE, SPEED_MASS_FIGURE = "fig_angles.png", "fig_speed_mass.png"
DISTRIBUTIONS_FIGURE = "fig_distributions.png"
FIGURE_FILES = (ENERGY_FIGURE, SPEED_FIGURE, MASS_FIGURE, ANGLES_FIGURE, SPEED_MASS_FIGURE,
                DISTRIBUTIONS_FIGURE)
SHEET_FILE = "sheet.png"
#: the catalog's other tables
SIZE_TABLE_FILE, MASS_SPEED_FILE = "size_distribution.csv", "mass_speed.csv"
FRAGMENT_DUMP_FILE, LABELS_FILE = "fragments.dump", "fragment_labels.csv"
#: the pictures (--pictures)
SNAPSHOTS_FILE, MOVIE_FILE, SLICES_FILE = "snapshots.png", "impact.gif", "slices.png"
ANALYSIS = (CATALOG_FILE, SUMMARY_FILE, CHECKS_FILE, ENERGY_FIGURE, SPEED_FIGURE, MASS_FIGURE,
            ANGLES_FIGURE, SPEED_MASS_FIGURE, SHEET_FILE, SNAPSHOTS_FILE, MOVIE_FILE,
            DISTRIBUTIONS_FIGURE, SIZE_TABLE_FILE, MASS_SPEED_FILE, FRAGMENT_DUMP_FILE,
            LABELS_FILE, SLICES_FILE)
PARTIAL_DIR = "partial"
