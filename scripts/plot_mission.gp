# flytrap-mission plots (gnuplot); also in scripts/plot_mission.gp
# usage: gnuplot -e "dir='DIR'" plot_mission.gp    (reads DIR/trajectory.csv)
if (!exists("dir")) dir = "."
f = dir."/trajectory.csv"
set datafile separator ","
set terminal pngcairo size 1200,700 enhanced font "Sans,11"
set key outside right top
set grid
set output dir."/top_view.png"
set title "Top view (x-y)"
set xlabel "x [m]"; set ylabel "y [m]"
set size ratio -1
plot f u 11:12 w l lw 1 lc rgb "#888888" t "target UAV", \
     f u 14:15 w l lw 1 lc rgb "#e69f00" t "ball", \
     f u 4:5 w l lw 2 lc rgb "#0072b2" t "interceptor"
set size noratio
set output dir."/side_view.png"
set title "Side view (x-z)"
set xlabel "x [m]"; set ylabel "z [m]"
plot f u 11:13 w l lw 1 lc rgb "#888888" t "target UAV", \
     f u 14:16 w l lw 1 lc rgb "#e69f00" t "ball", \
     f u 4:6 w l lw 2 lc rgb "#0072b2" t "interceptor"
set output dir."/ball_distance.png"
set title "Distance ball - gripper, FSM state as coloured bands"
set xlabel "t [s]"; set ylabel "distance [m]"
set logscale y
set yrange [0.05:200]
set style fill transparent solid 0.25 noborder
set boxwidth 0.05 absolute
set palette maxcolors 12
set palette defined (0 "#cccccc", 1 "#999999", 2 "#56b4e9", 3 "#009e73", 4 "#f0e442", 5 "#d55e00", 6 "#cc79a7", 7 "#0072b2", 8 "#e69f00", 9 "#000000", 10 "#777777", 11 "#444444")
set cbrange [-0.5:11.5]
set cbtics ("START" 0, "TAKE_OFF" 1, "SEARCH" 2, "FOLLOW_LR" 3, "FOLLOW_SR" 4, "CATCH" 5, "DELIVER" 6, "SEARCH_BLN" 7, "APPROACH_BLN" 8, "BURST" 9, "LAND" 10, "DONE" 11)
plot f u 1:(200):3 w boxes lc palette notitle, \
     f u 1:($19 > 0 ? $19 : 0.05) w l lw 2 lc rgb "#000000" t "ball distance"
unset logscale y
unset colorbox
set yrange [*:*]
set output dir."/speed.png"
set title "Speed"
set xlabel "t [s]"; set ylabel "[m/s]"
plot f u 1:10 w l lw 2 lc rgb "#0072b2" t "interceptor", \
     f u 1:(sqrt($23**2+$24**2+$25**2)) w l lw 1 lc rgb "#888888" t "target UAV"
set output dir."/solve_times.png"
set title "Controller (NMPC) time per call"
set xlabel "t [s]"; set ylabel "[us]"
plot f u 1:21 w l lw 1 lc rgb "#d55e00" t "solve time"
