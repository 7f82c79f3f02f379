% lbexp: run the ResNet code's DNNSim (its code, unmodified, on the path) for N Euler steps on fixed
% weights and a fixed x(0), for the architectures "Res" (ResGrad.m) and "Ful" (FulGrad.m, the chain),
% with Main_Comparative_Simulation.m's settings, and log what lbexp compares.
% Usage: octave-cli trace.m CODE_DIR WEIGHTS_TXT X0_TXT OUT_DIR N TAG    (make_traces.py runs it)
args = argv();
codedir = args{1}; wfile = args{2}; xfile = args{3}; outdir = args{4}; N = str2num(args{5}); tag = args{6};
addpath(codedir);
addpath(fileparts(mfilename("fullpath")));   % mstr.m
load(fullfile(codedir, "Config.mat"));      % A and omega, as the script loads them
vecV = load(wfile); x0 = load(xfile);
n = 10; act = "tanh"; k = 1; m = 10; L = 10;
step_size = 0.01; simtime = N * step_size; ke = 10; ks = 0; Gamma = 5;
for arch = {"Res", "Ful", "Mono"}
  a = arch{1};
  [e, ftilde, u, V, x] = DNNSim(mstr(a), k, L, m, n, act, A, omega, vecV, step_size, simtime, x0, ke, ks, Gamma);
  dlmwrite(fullfile(outdir, [tag a "_x.txt"]), x', "precision", "%.17g");
  dlmwrite(fullfile(outdir, [tag a "_u.txt"]), u', "precision", "%.17g");
  dlmwrite(fullfile(outdir, [tag a "_ftilde.txt"]), ftilde', "precision", "%.17g");
  dlmwrite(fullfile(outdir, [tag a "_theta_final.txt"]), V(:, end), "precision", "%.17g");
end
