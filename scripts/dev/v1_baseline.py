#!/usr/bin/env python3
"""Dev-only: the v1 recognizer (commit 9518465, features diversign-hand-v1) under the four protocols of
docs/recognition.md, for docs/recognition-eval/v1-baseline.md. Build the old binary first:
  git worktree add /work/v1tree 9518465 && (cd /work/v1tree && CARGO_TARGET_DIR=/work/v1target cargo build --release -p diversign)
then run from the repository root: python3 scripts/dev/v1_baseline.py
The splits are the same as `refset evaluate --protocol all` (v1 has no --protocol: each split is
given as --train/--test files; tests of gestures a split lacks are left out, as v2 does)."""
B='/work/v1target/release/diversign'
D='/work/main/data/landmarks'
T='/tmp/v1e'; os.makedirs(T, exist_ok=True)
SRC=['sparrow','drone','scuba','mediapipe_samples']
VOC=['Hold','Diving','Surfacing','Tracking','Left','Right','SurfacingTop']
rows={}; header=None
for s in SRC:
    with open(f'{D}/{s}/landmarks.csv') as f:
        r=list(csv.reader(f)); header=r[0]; rows[s]=r[1:]
def write(name, rs):
    p=f'{T}/{name}.csv'
    with open(p,'w',newline='') as f:
        w=csv.writer(f, lineterminator='\n'); w.writerow(header); w.writerows(rs)
    return p
POSE=header.index('pose')
def run(train, test, by, tag):
    out=f'{T}/out-{tag}'
    subprocess.run([B,'refset','evaluate','--train',*train,'--test',*test,'--mirror','Left=Right','--calibrate-by',by,'--quantiles','0.98','--ignore','no_class','--out',out],check=True,capture_output=True)
    return json.load(open(f'{out}/scores.json'))['main']
def pool(results, has_filter=None):
    tp=collections.Counter(); sup=collections.Counter(); unk=[0,0]; rej=[0,0]
    for m in results:
        for c in m['per_class']:
            if c['support']:
                sup[c['class']]+=c['support']; tp[c['class']]+=round((c['recall'] or 0)*c['support'])
        if m['n_unknown']: unk[0]+=round(m['unknown_accepted']*m['n_unknown']); unk[1]+=m['n_unknown']
        if m['n_known']: rej[0]+=round(m['known_rejected']*m['n_known']); rej[1]+=m['n_known']
    single=[c for c in sup if c!='SurfacingTop']
    bal=sum(tp[c]/sup[c] for c in single)/len(single)
    return bal, unk, rej, {c: round(tp[c]/sup[c],4) for c in sup}
for by in ['group','session']:
    res={}
    # (a) cv 2
    out=f'{T}/cv-{by}'
    subprocess.run([B,'refset','evaluate','--train',*[f'{D}/{s}/landmarks.csv' for s in SRC],'--cv','2','--mirror','Left=Right','--calibrate-by',by,'--quantiles','0.98','--ignore','no_class','--out',out],check=True,capture_output=True)
    res['a']=pool([json.load(open(f'{out}/scores.json'))['main']])
    # (b) pose out
    rs=[]
    for p in ['p0','p1','p2']:
        tr=[r for s in SRC for r in rows[s] if not (s=='scuba' and r[POSE]==p)]
        te=[r for r in rows['scuba'] if r[POSE]==p]
        labs=set(r[0] for r in tr)
        te=[r for r in te if r[0] in labs or r[0] not in VOC]
        rs.append(run([write(f'tr-{p}',tr)],[write(f'te-{p}',te)],by,f'b{p}{by}'))
    res['b']=pool(rs)
    rs=[]
    for s in SRC:
        tr=[r for t in SRC if t!=s for r in rows[t]]
        labs=set(r[0] for r in tr)|({'Left','Right'} & set(r[0] for r in tr) and {'Left','Right'})
        te=[r for r in rows[s] if r[0] in labs or r[0] not in VOC]
        rs.append(run([write(f'tr-{s}',tr)],[write(f'te-{s}',te)],by,f'c{s}{by}'))
    res['c']=pool(rs)
    for k,(bal,unk,rej,per) in res.items():
        print(f'v1 calibrate-by {by} ({k}): balanced {bal*100:.2f}% rejected {rej[0]}/{rej[1]} ({100*rej[0]/max(rej[1],1):.2f}%) unknown accepted {unk[0]}/{unk[1]} ({100*unk[0]/max(unk[1],1):.2f}%) {per}')
