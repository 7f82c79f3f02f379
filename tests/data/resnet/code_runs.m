% lbexp: the ResNet code's DNNSim (unmodified, on the path) for its whole 10 s, Res and Ful, on each
% weight file W_DIR/w<seed>.txt (lbexp's resnet_res draws) from x(0) in X0_TXT, with
% Main_Comparative_Simulation.m's settings; one CSV row per run: whether the state stayed finite and
% within 1e6 (lbexp's solver.max_state), and the code's e, f - Phi and u RMS over its 1000 steps.
% Usage: octave-cli code_runs.m CODE_DIR W_DIR X0_TXT OUT_CSV SEEDS     (code_runs.py runs it)
args = argv();
codedir = args{1}; wdir = args{2}; xfile = args{3}; outcsv = args{4}; seeds = str2num(args{5});
addpath(codedir); addpath(fileparts(mfilename("fullpath")));     % mstr.m
load(fullfile(codedir, "Config.mat")); x0 = load(xfile);
fid = fopen(outcsv, "w");
fprintf(fid, "seed,arch,finite,e_rms,ferr_rms,u_rms\n");
for s = 0:seeds - 1
  vecV = load(fullfile(wdir, sprintf("w%d.txt", s)));
  for arch = {"Res", "Ful"}
    [e, ftilde, u, V, x] = DNNSim(mstr(arch{1}), 1, 10, 10, 10, "tanh", A, omega, vecV, 0.01, 10, x0, 10, 0, 5);
    E = e(:, 1:1000); F = ftilde(:, 1:1000); U = u(:, 1:1000);
    fprintf(fid, "%d,%s,%d,%.17g,%.17g,%.17g\n", s, arch{1}, all(isfinite(x(:))) && max(abs(x(:))) <= 1e6, ...
            norm(sqrt(mean(E.^2, 2))), norm(sqrt(mean(F.^2, 2))), norm(sqrt(mean(U.^2, 2))));
    fflush(fid);
  end
end
fclose(fid);
