# gnuplot -e "dir='...'; out='...png'" plot_moving_target.gp  (see plot_moving_target.sh)
set terminal pngcairo size 1100,600 enhanced font 'Sans,11'
set output out
set title "CHOMP (paper weights 1, 5, 10, 15) + min-snap (f_v = 1) around a moving target UAV, top view\nTarget (R = 1.5 m) moves -y at 2 m/s; circles: its body at six times, colour = time [s]"
set xlabel "x [m]"
set ylabel "y [m]"
set size ratio -1
set xrange [8:92]
set yrange [8:40]
set grid
set key top left box opaque
set cblabel "t [s]"
set palette defined (0 '#2166ac', 0.5 '#1a9850', 1 '#d73027')
plot dir.'/mt_obstacles.dat' using 1:2:3 with lines lw 2 lc palette title 'target body (physical radius)', \
     dir.'/mt_path.dat' every ::0::0 using 1:2 with points pt 7 ps 1.5 lc rgb 'black' title 'start', \
     dir.'/mt_path.dat' using 1:2 with lines dt 2 lc rgb '#888888' title 'CHOMP path (100 points)', \
     dir.'/mt_traj.dat' using 2:3:1 with lines lw 2.5 lc palette notitle, \
     dir.'/mt_traj.dat' every 40 using 2:3 with points pt 6 ps 1.2 lc rgb 'black' title 'trajectory, every 40th sample', \
     "< printf '10 15\n90 20\n'" using 1:2 with lines dt 3 lc rgb '#555555' title 'straight line', \
     dir.'/mt_closest.dat' using 5:6:(1.5) with circles lw 3 lc rgb 'black' title 'body at closest approach', \
     dir.'/mt_closest.dat' using 2:3 with points pt 9 ps 2 lc rgb 'black' title 'interceptor then'
