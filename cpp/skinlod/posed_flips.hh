// The pose-flip test of one triangle over many poses at once (ModPoseFlipT's inner loop).
#pragma once

namespace skinlod {

// A triangle in n poses, as runs of n numbers: corner[3 * c + k] is coordinate k of corner c
// before the move, moved[3 * c + k] after it (the same runs but for the moved corner's).
// flags[j] = 1 where moving the corner turns the normal of pose j by more than acos(min_cos) or
// collapses the face to (near) zero area, and the face's squared doubled area before the move is
// above min_area2 (and above zero); else 0. The same arithmetic as a test pose by pose.
void posed_flips(const double* const corner[9], const double* const moved[9], double min_area2, double min_cos,
                 int n, unsigned char* flags);

}  // namespace skinlod
