#include "fem/cable_commands.hpp"

#include <cmath>

#include "fem/errors.hpp"

namespace fem {

void check_cable_command(int c, const std::string& name, bool force, double d, double f,
                         double max_displacement, double rest_length) {
  if (!force) {
    if (!std::isfinite(d)) {
      throw InputError(concat("cable ", c, " '", name, "': displacement command is ", d));
    }
    if (d > max_displacement) {
      throw InfeasibleCommandError(concat("cable ", c, " '", name, "': displacement ", d,
                                          " m exceeds its limit ", max_displacement, " m"),
                                   c);
    }
    if (d >= rest_length) {
      throw InfeasibleCommandError(concat("cable ", c, " '", name, "': displacement ", d,
                                          " m is not shorter than the cable (", rest_length, " m)"),
                                   c);
    }
  } else {
    if (!std::isfinite(f)) {
      throw InputError(concat("cable ", c, " '", name, "': force command is ", f));
    }
    if (f < 0) {
      throw InfeasibleCommandError(
          concat("cable ", c, " '", name, "': tension ", f, " N < 0 (cables only pull)"), c);
    }
  }
}

}  // namespace fem
