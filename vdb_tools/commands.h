#pragma once
/// The subcommands of `barcast` other than render and info, each a thin front end over the library:
/// add_*_command declares its options on the app; run_* is called when it was given.
#include <CLI/CLI.hpp>

namespace barcast::cli {

/// `barcast convert mesh|volume IN OUT.vdb [...]`. Returns the command's exit code.
void add_convert_command(CLI::App& app);
bool convert_command_given();
int run_convert_command();

/// `barcast batch MANIFEST.json | STEP IN OUT --frames ...`.
void add_batch_command(CLI::App& app, const char* executable);
bool batch_command_given();
int run_batch_command();

/// `barcast texture make|contour IN OUT [...]`.
void add_texture_command(CLI::App& app);
bool texture_command_given();
int run_texture_command();

}  // namespace barcast::cli
