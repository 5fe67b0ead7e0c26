// The paper's Tables I and II, as published (SR in %, Err in mm over
// successes, NA where not reported). Copied into the project so that reports
// can print the paper's figures beside ours without reading anything outside.
#include "paper_reference.h"

namespace clap::eval {

const char* paper_tables_csv() {
  return R"(table,regime,colours,method,P1_SR,P2_SR,P2_err_mean,P2_err_std,P4_SR,P4_err_mean,P4_err_std,avg_SR
I,single,mono,ACT,30,0,NA,NA,0,NA,NA,10.00
I,single,mono,DP,45,0,NA,NA,0,NA,NA,15.00
I,single,mono,DP3,20,0,NA,NA,0,NA,NA,6.67
I,single,mono,X-VLA,60,65,13.29,2.82,45,23.82,5.38,56.67
I,single,mono,pi0,35,30,14.87,4.16,10,NA,NA,25.00
I,single,mono,pi0.5,75,60,12.53,4.32,50,23.06,10.12,61.67
I,single,mono,CLAP,100,90,11.12,4.31,80,14.62,3.35,90.00
I,single,poly,ACT,15,0,NA,NA,0,NA,NA,5.00
I,single,poly,DP,20,0,NA,NA,0,NA,NA,6.67
I,single,poly,DP3,20,0,NA,NA,0,NA,NA,6.67
I,single,poly,X-VLA,55,60,13.94,2.05,45,21.77,2.87,53.33
I,single,poly,pi0,30,30,12.92,4.12,5,NA,NA,21.67
I,single,poly,pi0.5,65,60,13.64,4.20,55,20.59,2.50,60.00
I,single,poly,CLAP,95,80,9.54,3.29,70,17.31,7.47,81.67
I,multi,mono,X-VLA,80,85,10.72,2.87,75,17.78,3.76,80.00
I,multi,mono,pi0,50,45,13.32,4.02,20,NA,NA,38.33
I,multi,mono,pi0.5,75,75,10.47,4.23,60,18.74,5.25,70.00
I,multi,mono,CLAP,100,100,8.42,3.92,90,15.92,4.32,96.67
I,multi,poly,X-VLA,95,85,10.27,3.20,80,19.06,2.78,86.67
I,multi,poly,pi0,85,60,10.55,3.70,30,22.87,3.02,58.33
I,multi,poly,pi0.5,90,80,9.38,3.77,70,18.86,3.86,80.00
I,multi,poly,CLAP,100,100,7.50,2.82,90,13.51,3.68,96.67
II,multi,mono,full,100,100,8.42,NA,90,15.92,NA,96.67
II,multi,mono,no-interrupt,100,90,10.79,NA,85,18.48,NA,91.67
II,multi,mono,no-fusion,90,90,10.72,NA,80,17.78,NA,86.67
II,multi,mono,no-feedback,95,85,10.68,NA,75,18.04,NA,85.00
II,multi,mono,no-patches,90,85,13.39,NA,75,20.35,NA,83.33
II,multi,mono,no-all,75,75,10.47,NA,60,18.74,NA,70.00
)";
}

}  // namespace clap::eval
